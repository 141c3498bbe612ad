"""Reproduction studies of the two reference experiments: the porous-polyimide window-cage
study (7005C, five pocket layouts) and the crown-cage study ("Impact of Crown-Type Cage
Eccentricity in New Energy Vehicle Motor Ball Bearings on Their Dynamic Performance",
Machines 2025, 13(11), 991, doi:10.3390/machines13110991).

- `window`: the 7005C window cage, layouts × the six load cases at 3000 r/min (`window.py`);
- `crown`: the 6207 crown cage, one-at-a-time sweeps of R, H, L, Rz at Fr = 2000 N,
  20 000 r/min (`crown.py`).

Both run their cases in worker processes (`cage_env.workers.make_executor`) through `runner.py`,
which saves each finished case as ``DIR/cases/<case_id>.json`` (+ ``.npz`` with the
decimated series the figures need) and skips finished cases on a rerun. Tables (CSV and
JSON) and PNG figures are then built from the saved cases. The command is
``cage-env reproduce {window,crown} --out DIR`` (`cli.py`).
"""
