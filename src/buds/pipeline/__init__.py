"""The main job: collect → train → evaluate → report (``buds reproduce``)."""
