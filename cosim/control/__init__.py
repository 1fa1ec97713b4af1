"""The control: what a controller is to the master (:mod:`.protocol`), the paper's MPC (:mod:`.mpc`) and its QP
solver (:mod:`.qp`), the C controller's QP map (:mod:`.codegen`), the estimators (:mod:`.estimation`), the path
governor (:mod:`.governor`), the classical baseline (:mod:`.baseline`), the peers' MPCs (:mod:`.peers`), the safe
stop's brake (:mod:`.brake`) and the sprayer's rate control (:mod:`.sprayer`). Imports the configuration only."""
