"""Starting the nodes: the launch plan, ``bringup`` and the stage and excitation runs."""
