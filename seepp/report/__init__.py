"""The report: the paper's tables and figures and the gallery, from every evaluated run."""
