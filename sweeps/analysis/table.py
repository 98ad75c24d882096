#!/usr/bin/env python3
"""Result table of a sweep database for docs/INVESTIGATIONS.md (items 4 and 7).

usage: table.py DB [SWEEP_NAME ...]

Per finished job: the point, Phi +- err, <|Phi|> (the mean of |Phi| over the sub-windows: a
roll that reverses its sense of rotation averages to Phi ~ 0 but keeps <|Phi|> large; noise
alone gives ~0.5-0.9 here), rolls, v_max (largest cell velocity of the stored
field, the number `sweep plot` puts in the velocity figure's title), f_3 (the fraction of
the field's cells whose mean velocity is more than 3 errors from zero, |v| > 3 |err|; for pure
noise ~1e-4, so a few per cent means a flow, whatever the number of rolls; Phi is blind to two
symmetric rolls), T = kinetic energy per disk at t_end, the
pair-collision rate per disk, the energy lost per pair collision, T_0 (the granular temperature
(m/2)<|v - <v>|^2> of the lowest grid row, sample-weighted, species 1) and the Froude number
that T_0 gives, F_0 = m g L_z / T_0 (the hydrodynamic definition, with the measured base
temperature in place of m (A omega)^2 / 2), and the run's wall time.
Reads the database only (read-only)."""
import json, math, sqlite3, sys

db = sys.argv[1]
names = sys.argv[2:]
c = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
q = """SELECT j.id, s.name, j.gravity, j.law, j.v0, j.r11, j.r22, j.R, j.F_r, j.chi, j.R_eff, j.n,
          j.t_end, j.lz, r.phi, r.phi_err, r.phi_abs, r.rolls, r.kinetic, r.dissipated, r.summary_json, r.wall_s,
          m.fields_json
       FROM jobs j JOIN sweep_jobs sj ON sj.job_id = j.id JOIN sweeps s ON s.id = sj.sweep_id
       JOIN results r ON r.job_id = j.id LEFT JOIN measurements m ON m.job_id = j.id
       ORDER BY s.id, j.id"""
print("| sweep | job | g | F_r | law | v0 | r11 | chi | R (R_eff) | Phi +- err | <abs Phi> | rolls | v_max | f_3 | T | coll/disk/tau | loss/coll | T_0 | F_0 | wall |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for (jid, name, g, law, v0, r11, r22, R, Fr, chi, Reff, n, tend, lz, phi, err, pabs, rolls, kin, diss,
     sj, wall, fj) in c.execute(q):
    if names and name not in names:
        continue
    s = json.loads(sj)
    pair = s["collisions_by_kind"]["pair"]
    vmax = snr = T0 = float("nan")
    if fj:
        f = json.loads(fj)
        vs = [(v, e) for v, e in zip(f["velocity"], f["velocity_err"]) if v is not None]
        sp = [math.hypot(*v) for v, _ in vs]
        vmax = max(sp)
        sp1 = f["species"][0]
        nx = f["grid"]["nx"]
        row = [(w, t) for w, t in zip(sp1["disk_samples"][:nx], sp1["temperature"][:nx]) if t is not None]
        T0 = sum(w * t for w, t in row) / sum(w for w, _ in row)
        sig = [math.hypot(*v) > 3 * math.hypot(*e) for v, e in vs if e is not None]
        snr = sum(sig) / len(sig)
    v0s = "sqrt(g)" if v0 is None and law == "velocity" else ("-" if law == "constant" else f"{v0:g}")
    print(f"| {name} | {jid} | {g:g} | {Fr:.3g} | {law} | {v0s} | {r11:.5f} | {chi:g} | {R:.3g} ({Reff:.3g}) "
          f"| {phi:+.2f} +- {err:.2f} | {pabs:.2f} | {rolls} | {vmax:.2f} | {100 * snr:.0f} % | {kin / n:.0f} "
          f"| {pair / n / tend:.1f} | {diss / pair:.3g} | {T0:.0f} | {g * lz / T0:.2g} | {wall:.1f} s |")
