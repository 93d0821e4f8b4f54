"""``python -m piezo_sim.bringup``: the ``bringup`` command."""

from piezo_sim.bringup.cli import main

raise SystemExit(main())
