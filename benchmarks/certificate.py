"""The C controller's worst case over a sampled region (cosim/sim/certificate.py): on every built-in scenario the
C controller runs, 10 000 samples of states and references on the host, the solver's iterations against its caps
(the active set's; the interior point's where the active set handed over);
and on the Cortex-M7 (qemu-system-arm, instructions counted) 1 000 of circle-feasible's, the worst step's
instructions.

    python benchmarks/certificate.py
"""

from __future__ import annotations

from sprayer_cosim.cosim.config.c_support import c_controller_refusal
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.certificate import certify
from sprayer_cosim.fmu.targets import TARGETS

SAMPLES = 10_000


def main() -> None:
    head = "| scenario | samples | target | iterations: median | p99 | max | active set's cap | handed over |"
    print(head + " interior point at its cap | solved | worst step [instructions] |")
    print("| --- " * 11 + "|")
    rows = [(n, SAMPLES, "host") for n in builtin_scenarios() if not c_controller_refusal(load_scenario(n))]
    if not TARGETS["cortex-m7"].missing():
        rows.append(("circle-feasible", 1_000, "cortex-m7"))
    for name, n, target in rows:
        c = certify(load_scenario(name), n, seed=7, target=target)
        worst = "" if c["instructions_max"] is None else f"{c['instructions_max']:.0f}"
        print(
            f"| {name} | {n} | {target} | {c['iterations_median']:.0f} | {c['iterations_p99']:.0f} | "
            f"{c['iterations_max']} | {c['active_set_cap']} | {c['handed_over']} | {c['at_cap']} | {c['solved']} | "
            f"{worst} |"
        )


if __name__ == "__main__":
    main()
