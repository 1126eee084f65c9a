"""Learning algorithms, one package each, found and named by ``registry``."""
