"""The application: the command line (``python -m rescue_vslam``) and its modes."""
