"""Sensitivity of the paper's headline (which vehicle moves most laterally in the summary
window) to the assumptions the paper leaves open, on the shared cable-stayed bridge under
El Centro (docs/model.md, "Sensitivity of the headline").

For each variant it writes a study file (the paper's Fig. 6 sweeps: 0-30 m/s by 2 from the
entry, and every deck node at 20 m/s, for car, bus and truck given as full parameter
objects), runs `quakedrive study` on it and prints each vehicle's largest maximum lateral
displacement in the window over each sweep, and the order they come in.

    cargo build --release
    python3 scripts/sensitivity/headline.py [--quakedrive target/release/quakedrive] \
        [--data ../shared/data/bridges/cable-stayed-1330] [--work /tmp/sensitivity]

Nothing here tunes a preset: each variant is one defensible reading of what the paper
leaves open, applied to all three vehicles alike where it is a property of all three.
"""

import argparse
import copy
import json
import os
import subprocess

G = 9.81


def presets(quakedrive):
    out = subprocess.run([quakedrive, "presets"], check=True, capture_output=True, text=True)
    return {v["name"]: v for v in json.loads(out.stdout)}


def roll_margin(v, factor):
    """K_phi = m g h + factor x (the preset's K_phi - m g h): the stability margin scaled."""
    m = v["body_mass_kg"] + 4 * v["tyre_mass_kg"]
    mgh = m * G * v["cg_height_m"]
    v["roll_stiffness_n_m_per_rad"] = mgh + factor * (v["roll_stiffness_n_m_per_rad"] - mgh)


def yaw_index(v, index):
    """I_z = index x m l_f l_r (the presets' dynamic index is 1)."""
    m = v["body_mass_kg"] + 4 * v["tyre_mass_kg"]
    v["yaw_inertia_kg_m2"] = index * m * v["cg_to_front_axle_m"] * v["cg_to_rear_axle_m"]


def friction(v, mu):
    v["friction_coefficient"] = mu


def variants(base):
    """(name, vehicles, field key) for every variant."""
    def each(change, *args, only=None):
        vs = copy.deepcopy(base)
        for name, v in vs.items():
            if only is None or name in only:
                change(v, *args)
        return vs

    return [
        ("presets (as shipped)", copy.deepcopy(base), "opensees"),
        ("bus, truck K_phi: half the car's stability margin", each(roll_margin, 0.5, only=("bus", "truck")), "opensees"),
        ("bus, truck K_phi: twice the car's stability margin", each(roll_margin, 2.0, only=("bus", "truck")), "opensees"),
        ("bus, truck K_phi: 4x the car's margin (stiff air suspension)", each(roll_margin, 4.0, only=("bus", "truck")), "opensees"),
        ("mu = 0.8 for all three", each(friction, 0.8), "opensees"),
        ("mu = 0.99 for all three (the car's tyre set)", each(friction, 0.99), "opensees"),
        ("mu = 0.6 for all three (wet)", each(friction, 0.6), "opensees"),
        ("I_z = 0.8 m l_f l_r", each(yaw_index, 0.8), "opensees"),
        ("I_z = 1.2 m l_f l_r", each(yaw_index, 1.2), "opensees"),
        ("bus and truck on the car's tyre set", tyre_swap(base), "opensees"),
        ("deck response from the modes, exact integration", copy.deepcopy(base), "exact"),
        ("deck response from the modes, Newmark at 0.01 s", copy.deepcopy(base), "newmark"),
    ]


def tyre_swap(base):
    """The bus and truck on the car's 205/60R15 set, its nominal load scaled to theirs."""
    vs = copy.deepcopy(base)
    car_tyre = base["car"]["tyre"]
    for name in ("bus", "truck"):
        tyre = copy.deepcopy(car_tyre)
        scale = base[name]["tyre"]["coefficients"]["nominal_load_n"] / car_tyre["coefficients"]["nominal_load_n"]
        tyre["coefficients"]["nominal_load_n"] *= scale
        vs[name]["tyre"] = tyre
    return vs


def fields(data, work, quakedrive):
    ground = {"ground": [os.path.join(data, "ground_motion/elcentro.txt")], "ground_units": "g",
              "axes": "X=#1,Y=#1,Z=0.667*#1"}
    out = {"opensees": dict(ground, bridge=[os.path.join(data, "nodes.csv")] +
                            [os.path.join(data, f"run_XYZ/deck_accel_{a}.out") for a in "XYZ"])}
    for integrator in ("exact", "newmark-average"):
        deck = os.path.join(work, f"deck-{integrator}.json")
        if not os.path.exists(deck):
            subprocess.run([quakedrive, "deck-response", "--ground", ground["ground"][0],
                            "--ground-units", "g", "--axes", ground["axes"],
                            "--modes", os.path.join(data, "modes.csv"),
                            "--shapes", os.path.join(data, "mode_shapes_deck.csv"),
                            "--nodes", os.path.join(data, "nodes.csv"),
                            "--integrator", integrator, "--out", deck],
                           check=True, capture_output=True)
        out["exact" if integrator == "exact" else "newmark"] = dict(ground, bridge=[deck])
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--quakedrive", default="target/release/quakedrive")
    p.add_argument("--data", default="../shared/data/bridges/cable-stayed-1330")
    p.add_argument("--work", default="/tmp/sensitivity")
    a = p.parse_args()
    a.data = os.path.abspath(a.data)
    os.makedirs(a.work, exist_ok=True)
    base = presets(a.quakedrive)
    fs = fields(a.data, a.work, a.quakedrive)
    print("| variant | speed sweep: car / bus / truck [m] | origin sweep: car / bus / truck [m] | order (largest of both) |")
    print("|---|---|---|---|")
    for k, (name, vs, field) in enumerate(variants(base)):
        vehicles = [vs[n] for n in ("car", "bus", "truck")]
        study = {"fields": [fs[field]],
                 "sweeps": [{"vehicles": vehicles, "speeds_m_s": {"from": 0, "to": 30, "step": 2}},
                            {"vehicles": vehicles, "origins": "all_nodes", "speeds_m_s": [20]}]}
        path = os.path.join(a.work, f"study-{k}.json")
        with open(path, "w") as f:
            json.dump(study, f)
        out = path.replace(".json", "-out.json")
        subprocess.run([a.quakedrive, "study", path, "--out", out], check=True, capture_output=True)
        runs = json.load(open(out))["runs"]
        n_speed = 3 * 16
        best = {}
        for r in runs:
            sweep = "speed" if r["run"] < n_speed else "origin"
            key = (sweep, r["vehicle"])
            best[key] = max(best.get(key, 0.0), r["measures"]["max_lateral_displacement_m"])
        names = ("car", "bus", "truck")
        both = {n: max(best[("speed", n)], best[("origin", n)]) for n in names}
        order = " > ".join(sorted(names, key=lambda n: -both[n]))
        cell = lambda s: " / ".join(f"{best[(s, n)]:.3f}" for n in names)
        print(f"| {name} | {cell('speed')} | {cell('origin')} | {order} |", flush=True)


if __name__ == "__main__":
    main()
