"""After the run: metrics, plots, video, the paper's figures and claims."""
