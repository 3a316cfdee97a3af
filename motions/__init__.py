"""The built-in motion files (YAML), installed as the data package ``h5gym_motions``."""
