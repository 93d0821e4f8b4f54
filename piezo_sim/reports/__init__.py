"""Reports: the main job (``demo``) and the pages and figures of the studies."""
