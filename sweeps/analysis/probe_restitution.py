#!/usr/bin/env python3
"""Effective inelasticity of the velocity-dependent restitution law, measured (item 4).

usage: probe_restitution.py DB JOB_ID [DT] [SWEEP_BIN]

Takes the final state of job JOB_ID from the database (the steady state of that run) and
continues it for DT time units (default 2) three times with `sweep simulate --state-in`: with
the constant law alpha = r, with the velocity law at v0 = sqrt(g sigma) (the default), and
with v0 = 1. The energy lost per pair collision over the same short interval, from the same
start, is (m/4) <(1 - alpha^2) V_n^2> under each law, with the same distribution of impact
speeds V_n (DT is short against the time the temperature needs to relax). So

    f = loss per collision (velocity law) / loss per collision (constant law)
      = <(1 - alpha(V_n)^2) V_n^2> / ((1 - r^2) <V_n^2>)

is the factor by which the velocity dependence lowers the effective inelasticity, i.e.
R_eff / R (1 - r_eff ~ f (1 - r) for r near 1). The three continuations separate after a few
collisions (the dynamics is chaotic), so f carries a statistical error of ~1 % at DT = 2 with
~10^5 collisions; f_model is the same factor for a Maxwellian gas whose <V_n^2> = 4T is the one
measured with the constant law. Prints one line of JSON."""
import json, math, os, sqlite3, subprocess, sys, tempfile

db, job = sys.argv[1], int(sys.argv[2])
dt = float(sys.argv[3]) if len(sys.argv) > 3 else 2.0
exe = sys.argv[4] if len(sys.argv) > 4 else "target/release/sweep"
c = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
cfg = json.loads(c.execute("SELECT config_json FROM jobs WHERE id = ?", (job,)).fetchone()[0])
blob = c.execute("SELECT bytes FROM states WHERE job_id = ? AND kind = 'final'", (job,)).fetchone()[0]
T_end = c.execute("SELECT kinetic / n FROM results JOIN jobs ON jobs.id = job_id WHERE job_id = ?",
                  (job,)).fetchone()[0]


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(v)


def scene_toml(cfg):
    out = []
    for k, v in cfg.items():
        if not isinstance(v, (dict, list)) or (isinstance(v, list) and k != "species"):
            if v is not None:
                out.append(f"{k} = {toml_value(v)}")
    for k, v in cfg.items():
        if isinstance(v, dict):
            out.append(f"[{k}]")
            out += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items() if vv is not None]
        elif k == "species":
            for s in v:
                out.append("[[species]]")
                out += [f"{kk} = {toml_value(vv)}" for kk, vv in s.items() if vv is not None]
    return "\n".join(out) + "\n"


cfg = dict(cfg)
cfg["run"] = dict(cfg["run"], t_end=dt)
cfg.pop("observe", None)
cfg["base"] = {k: v for k, v in cfg["base"].items() if not (cfg["base"]["kind"] == "vibrating" and k == "temperature")}
res = {}
with tempfile.TemporaryDirectory() as d:
    st = os.path.join(d, "state.bin")
    open(st, "wb").write(blob)
    for label, law, v0 in [("constant", "constant", None), ("velocity", "velocity", None),
                           ("v0=1", "velocity", 1.0)]:
        c2 = dict(cfg)
        c2["restitution"] = dict(cfg["restitution"], law=law, v0=v0)
        path = os.path.join(d, f"{law}{v0}.toml")
        open(path, "w").write(scene_toml(c2))
        p = subprocess.run([exe, "simulate", path, "--state-in", st], capture_output=True,
                           text=True)
        if p.returncode != 0:
            sys.exit(f"sweep simulate failed: {p.stderr}\n{open(path).read()}")
        out = p.stdout
        s = json.loads(out)
        pair = s["collisions_by_kind"]["pair"]
        res[label] = {"loss_per_coll": s["energy"]["dissipated"] / pair, "pairs": pair}
def f_model(T, v0, r):
    """f for impact speeds of a 2D Maxwellian gas at temperature T (m = 1): collisions sample
    V_n with density ~ V_n exp(-V_n^2 / 4T), so <V_n^2> = 4T."""
    n = 20000
    h = 12 * math.sqrt(T) / n
    num = den = 0.0
    for i in range(1, n):
        v = i * h
        w = v * math.exp(-v * v / (4 * T)) * v * v
        a = 1 - (1 - r) * (v / v0) ** 0.75 if v < v0 else r
        num += w * (1 - a * a)
        den += w * (1 - r * r)
    return num / den


g = cfg["gravity"]
r = cfg["restitution"]["r11"]
lc = res["constant"]["loss_per_coll"]
vn2 = 4 * lc / (1 - r * r)  # <V_n^2> per collision, m = 1
print(json.dumps({
    "job": job, "g": g, "r": r, "v0_default": math.sqrt(g), "T_end": T_end, "dt": dt,
    "pairs": res["constant"]["pairs"], "rms_Vn": math.sqrt(vn2),
    "f_velocity": res["velocity"]["loss_per_coll"] / lc,
    "f_v0_1": res["v0=1"]["loss_per_coll"] / lc,
    "f_model_velocity": f_model(vn2 / 4, math.sqrt(g), r) if g > 0 else 1.0,
    "f_model_v0_1": f_model(vn2 / 4, 1.0, r),
}))
