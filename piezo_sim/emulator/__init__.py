"""
Device emulators for the hardware bridge: the simulated stage behind real sockets.

``realtime`` runs :class:`piezo_sim.plant.simulator.PiezoPlant` against the wall clock;
``gcs_server`` answers PI's GCS command language over TCP (the subset ``pipython`` and the
``pi_gcs`` driver use); ``rdt_server`` streams ATI Net F/T RDT packets over UDP; both can
inject faults. ``sim_driver`` is the bridge's ``sim`` driver; ``cli`` is ``stage_emulator``.
"""
