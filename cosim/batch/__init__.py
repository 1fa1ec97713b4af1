"""The batches: a sweep's design (:mod:`.sweep`), its run (:mod:`.run`) on an executor (:mod:`.executors`: this
process, a local pool, Dask) through its workers (:mod:`.workers`), its output folder (:mod:`.store`), the progress
display (:mod:`.progress`) and `cosim reproduce` (:mod:`.reproduce`), which runs on the same executors. Imports the
configuration, the control and the co-simulation."""
