"""Write the snapshot of a suite's store: per run, its store key, steps, dt, every stored error
norm and its wall time. The snapshot tests (tests/test_snapshot.py) compare later code with it.

usage: python tests/data/make_snapshot.py SUITE STORE OUT.json "NOTE"

Run it with the code the snapshot is to pin (the commit named in NOTE), on a store that suite
wrote from empty.
"""
import json
import sys
from importlib import metadata

from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import SUITES
from sphfdm import load_case

METRICS = ("steps", "dt", "linf", "l2", "l2_rel", "band_linf", "interface_linf", "front_error", "energy_error")
LIBRARIES = ("numpy", "scipy", "numba", "scikit-fem", "fipy")


def main(suite: str, store_path: str, out: str, note: str) -> None:
    store = ResultStore(store_path)
    runs = []
    for spec in SUITES[suite]().runs:
        key = store.key_for(load_case(spec.case).describe(), spec.method, spec.options_dict, spec.n)
        rec = store.get(key)
        if rec is None:
            raise SystemExit(f"{spec.label()} is not in {store_path}")
        if rec["status"] != "ok":
            raise SystemExit(f"{spec.label()}: {rec['status']}")
        run = {"case": spec.case, "method": spec.method, "options": spec.options_dict, "n": spec.n, "key": key,
               "wall_s": rec["wall_s"]}
        run.update({m: rec[m] for m in METRICS if rec.get(m) is not None})
        runs.append(run)
    libraries = {name: metadata.version(name) for name in LIBRARIES}
    with open(out, "w") as fh:
        json.dump({"note": note, "libraries": libraries, "runs": runs}, fh, indent=0)
        fh.write("\n")


if __name__ == "__main__":
    main(*sys.argv[1:5])
