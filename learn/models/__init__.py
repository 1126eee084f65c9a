"""What learners share: observation encoders and action heads (the algorithms are in ``learn.algos``)."""
