"""Skills discovered from unsegmented demonstrations (BUDS, the dissertation's bottom-up skill discovery).

``features`` reads each step's features, ``agglomerate`` builds a demonstration's tree of
segments and cuts its mid-level segments (``changepoint`` is the baseline that cuts them
by change points instead), ``partition`` clusters every demonstration's segments into
skills, ``discover`` runs the whole over a dataset and writes the sidecars, and ``score``
measures the segmentation against the scripted expert's phases.
"""
