"""The pose verdict of every shipped scenario: its whole ideal run (the free-flying camera, exact features; a
phased scenario on its robot with exact features, as the golden suite runs it), the final pose error split
along and outside ker L(s_d) (vservo_sim/linkage/pose_error.py), as a Markdown table on stdout.

Run: ``.venv/bin/python studies/verdicts.py`` (about a minute).
"""

from __future__ import annotations

from vservo_sim.app.process import configure

configure()

from vservo_sim.loop.runner import run  # noqa: E402 - after configure(): MUJOCO_GL first
from vservo_sim.scenario.plants import make_plant  # noqa: E402
from vservo_sim.scenario.scenario import list_scenarios, load_scenario  # noqa: E402


def _part(p: dict | None) -> str:
    return "-" if p is None else f"{p['translation_m']:.3g} m, {p['rotation_deg']:.3g} deg"


def main() -> None:
    print("| scenario | run | status | iterations | final \\|\\|s - s_d\\|\\| | dim ker L | total | along ker L"
          " | outside ker L | reached desired pose |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, _ in list_scenarios():
        sc = load_scenario(name)
        phased = sc.phases is not None
        if phased:
            sc = load_scenario(name, {"cart.features": "exact"})
        plant = make_plant(sc, ideal=not phased)
        try:
            s = run(sc, plant=plant).summary
        finally:
            plant.close()
        err = s["pose_error"]
        fen = s["final_error_norm"]
        print(f"| {name} | {'robot, exact features' if phased else 'ideal'} | {s['status']} | {s['iterations']}"
              f" | {'-' if fen is None else f'{fen:.2e}'} | {'-' if err is None else err['kernel_dim']}"
              f" | {_part(err)} | {_part(None if err is None else err['along_kernel'])}"
              f" | {_part(None if err is None else err['outside_kernel'])}"
              f" | {s['reached_desired_pose'] if err is not None else 'n/a: ' + s['pose_verdict']} |")


if __name__ == "__main__":
    main()
