"""The co-simulation: the master loop (:mod:`.runner`, with its parts, recording and metadata), the plant FMU
through FMPy (:mod:`.plant_fmu`), the C controller as an FMU (:mod:`.mpc_c`), one run's result files
(:mod:`.results`), the exchange with other tools (:mod:`.exchange`: SSP, FMI Cross-Check) and the design review
(:mod:`.review`). Imports the configuration and the control."""
