"""Writes a copy of a shipped scenario with N small boxes added far outside it (the broad-phase benchmark).

    python config/scenarios/generate_distant_clutter.py --base pipe --count 1000 --seed 0 --out /tmp/pipe_far.yaml
    aerial-cap benchmark --scenario-file /tmp/pipe_far.yaml --runs 5 --out out/far

The boxes (sides 0.1-0.5 m, random orientation) are drawn uniformly in a shell around the base scene: at
least `--gap` metres (default 10) outside its task workspace on x or y and within 30 m of it, from the floor
up to 5 m, so none of them can be reached by the robot and the plans are the base scenario's. Same seed, same
file. A 1000-box file is about 110 KB, so it is generated where it is needed (benchmark, test) rather than
shipped. Mesh files of the base scenario are made absolute so that the copy can live anywhere.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import yaml


def distant_boxes(lower: np.ndarray, upper: np.ndarray, count: int, seed: int, gap: float = 10.0,
                  reach: float = 30.0) -> list[dict]:
    rng = np.random.default_rng(seed)
    boxes = []
    while len(boxes) < count:
        x, y = rng.uniform(lower[:2] - gap - reach, upper[:2] + gap + reach)
        outside = max(lower[0] - x, x - upper[0], lower[1] - y, y - upper[1])
        if outside < gap:
            continue
        size = rng.uniform(0.1, 0.5, 3)
        z = rng.uniform(size[2] / 2, 5.0)
        boxes.append({"name": f"far_{len(boxes)}", "type": "box", "size": np.round(size, 3).tolist(),
                      "position": [round(float(x), 3), round(float(y), 3), round(float(z), 3)],
                      "rpy": np.round(rng.uniform(-np.pi, np.pi, 3), 3).tolist()})
    return boxes


def distant_clutter_scenario(base_file: Path, count: int, seed: int, gap: float = 10.0) -> dict:
    data = yaml.safe_load(base_file.read_text())
    for obstacle in data["obstacles"]:
        if "file" in obstacle:
            obstacle["file"] = str((base_file.parent / obstacle["file"]).resolve())
    if "robot" in data:
        data["robot"] = str((base_file.parent / data["robot"]).resolve())
    workspace = data["task"]["workspace"]
    data["obstacles"] += distant_boxes(np.array(workspace["min"], dtype=float), np.array(workspace["max"], dtype=float),
                                       count, seed, gap)
    data["name"] = f"{data['name']}_far{count}"
    data["description"] = (f"{data['name']}: the `{base_file.stem}` scenario with {count} boxes at least {gap:g} m "
                           f"outside its workspace (generate_distant_clutter.py, seed {seed}).")
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--base", default="pipe", help="a scenario of this directory (name without .yaml)")
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gap", type=float, default=10.0, help="smallest distance outside the workspace [m]")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    data = distant_clutter_scenario(Path(__file__).with_name(f"{args.base}.yaml"), args.count, args.seed, args.gap)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=200))
    print(f"{args.out}: {len(data['obstacles'])} obstacles")


if __name__ == "__main__":
    main()
