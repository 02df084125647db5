"""The study's tables.md: the paper's Tables 2–5 laid out as there, the target check, every configuration."""

from __future__ import annotations

from .measuring import CONTENDED_CPU

# the paper's tables name a scheduler and a cache option: each cell is that pair's fastest configuration
BEST_NOTE = ("Each cell: the scheduler and cache option's fastest configuration (over the packet widths swept; "
             "every configuration is under \"Every configuration\").")
TARGET = {"dataset": "blunt_fin", "size": 512, "traverse_s": 0.05, "speedup": 1.8, "bytes_per_tet": 40.0}


def _fmt_s(v) -> str:
    if v is None:
        return "–"
    return f"{v:.3f}" if v < 10 else f"{v:.1f}"


def _cell(results, ds, size, label, key="traverse_median_s") -> str:
    """The record of LABEL, or of a (scheduler, cache) pair its fastest configuration (the packet widths swept)."""
    r = _find_best(results, ds, size, *label) if isinstance(label, tuple) else _find(results, ds, size, label)
    if r is None:
        return "–"
    mark = (" ‡" if r["lost_rays"] else "") + (" †" if r.get("contended") else "")
    return _fmt_s(r[key]) + mark


def _find(results, ds, size, label, units="all"):
    for r in results:
        if (r["dataset"], int(r["size"]), r["label"], r["units"]) == (ds, int(size), label, units):
            return r
    return None


def _find_best(results, ds, size, scheduler, cache, units="all"):
    """The fastest single-precision record of SCHEDULER with CACHE (over its other parameters, e.g. the width)."""
    rs = [r for r in results if (r["dataset"], int(r["size"]), r["scheduler"], r["cache"], r["units"]) ==
          (ds, int(size), scheduler, cache, units) and r.get("precision", "single") == "single"]
    return min(rs, key=lambda r: r["traverse_median_s"]) if rs else None


def _sizes(results) -> list[int]:
    return sorted({int(r["size"]) for r in results})


def _datasets(doc) -> list[str]:
    """Datasets with records, in the study's order (re-measured records do not reorder them)."""
    have = {r["dataset"] for r in doc["records"]}
    order = [k for k in doc.get("datasets", {}) if k in have]
    return order + sorted(have - set(order))


def _ds_label(doc, key) -> str:
    return doc["datasets"].get(key, {}).get("label", key)


def pair_table(doc, title: str, pair: list[tuple[str, str]], note: str = "") -> str:
    """Rows: resolution; columns: datasets grouped by scheduler (the paper's layout)."""
    recs, dss = doc["records"], _datasets(doc)
    head = "| Resolution | " + " | ".join(f"{name}<br>{_ds_label(doc, d)}" for _, name in pair for d in dss) + " |"
    lines = [f"### {title}", "", head, "|---" * (1 + len(pair) * len(dss)) + "|"]
    for s in _sizes(recs):
        lines.append(f"| {s} × {s} | " + " | ".join(_cell(recs, d, s, lab) for lab, _ in pair for d in dss) + " |")
    if note:
        lines += ["", note]
    return "\n".join(lines) + "\n"


def speedups(doc) -> list[dict]:
    """Per dataset × size: the best configuration, its 1-CU time and the measured speedup."""
    out = []
    for d in _datasets(doc):
        for s in _sizes(doc["records"]):
            base = [r for r in doc["records"] if r["dataset"] == d and int(r["size"]) == s and r["units"] == "1"]
            if not base:
                continue
            b = base[0]
            best = _find(doc["records"], d, s, b["label"])
            if best is None:
                continue
            all_s = b.get("paired_traverse_median_s") or best["traverse_median_s"]
            out.append({"dataset": d, "size": s, "label": b["label"], "baseline_s": b["traverse_median_s"],
                        "best_s": all_s, "speedup": b["traverse_median_s"] / all_s,
                        "method": b["baseline_method"], "baseline_cpu_util": b["cpu_util"],
                        "best_cpu_util": best["cpu_util"], "units": best["compute_units"],
                        "contended": bool(b.get("contended") or best.get("contended"))})
    return out


def speedup_table(doc) -> str:
    sp, dss = speedups(doc), _datasets(doc)
    if not sp:
        return "### Speedups over the sequential baseline (Table 3)\n\nNo baseline was measured (`--no-baseline`).\n"
    get = {(x["dataset"], x["size"]): x for x in sp}
    head = ("| Resolution | " + " | ".join(f"1 CU<br>{_ds_label(doc, d)}" for d in dss) + " | "
            + " | ".join(f"speedup<br>{_ds_label(doc, d)}" for d in dss) + " |")
    lines = ["### Speedups over the sequential baseline (Table 3)", "",
             "Traversal medians (s) of the best configuration on one compute unit, and its speedup "
             "(1-CU median / the median of the same configuration re-timed on all compute units right after "
             "it); the configuration is named under the table.", "",
             head, "|---" * (1 + 2 * len(dss)) + "|"]
    for s in _sizes(doc["records"]):
        row = [_fmt_s(get[(d, s)]["baseline_s"]) if (d, s) in get else "–" for d in dss]
        row += [f"{get[(d, s)]['speedup']:.2f}×" + (" †" if get[(d, s)]["contended"] else "") if (d, s) in get else "–"
                for d in dss]
        lines.append(f"| {s} × {s} | " + " | ".join(row) + " |")
    lines += ["", "Best configuration per cell: " + "; ".join(
        f"{_ds_label(doc, x['dataset'])} {x['size']}²: {x['label']}" for x in sp) + "."]
    methods = sorted({r["baseline_method"] for r in doc["records"] if r["units"] == "1" and r.get("baseline_method")})
    method = doc["meta"].get("baseline_method") or ", ".join(methods) or "none"
    lines += ["", f"Baseline method: {method}."]
    if doc["meta"].get("baseline_fission_note"):
        lines += [f"Device fission: {doc['meta']['baseline_fission_note']}."]
    return "\n".join(lines) + "\n"


def all_table(doc) -> str:
    """Every configuration with every figure, one row each."""
    lines = ["### Every configuration", "",
             "| dataset | size | configuration | CUs | traverse median [min, max] s | total median s | Mrays/s | "
             "Msteps/s | work unit | work min / mean / max | imbalance | hit rate | overlap | mesh B/tet | "
             "peak device MiB | others' CPU | lost |",
             "|---" * 17 + "|"]
    rank = {d: i for i, d in enumerate(_datasets(doc))}
    for r in sorted(doc["records"],
                    key=lambda r: (rank[r["dataset"]], r["units"] != "all", int(r["size"]), r["label"])):
        hr = "–" if r.get("cache_hit_rate") is None else f"{100 * r['cache_hit_rate']:.1f} %"
        ov = "–" if r.get("overlap") is None else f"{100 * r['overlap']:.0f} %"
        unit = r["work_unit"].split(" (")[0]
        oc = "–" if r.get("others_cpu") is None else f"{r['others_cpu']:.2f}" + (" †" if r.get("contended") else "")
        lines.append(
            f"| {_ds_label(doc, r['dataset'])} | {r['size']} | {r['label']} | {r['compute_units']} | "
            f"{r['traverse_median_s']:.3f} [{r['traverse_min_s']:.3f}, {r['traverse_max_s']:.3f}] | "
            f"{r['total_median_s']:.3f} | {r['rays_per_s'] / 1e6:.2f} | {r['steps_per_s'] / 1e6:.1f} | {unit} | "
            f"{r['work_min']} / {r['work_mean']:.0f} / {r['work_max']} | {r['imbalance']:.2f} | {hr} | {ov} | "
            f"{r['bytes_per_tet']:.1f} | {r['peak_device_bytes'] / 2**20:.1f} | {oc} | "
            f"{'**' + str(r['lost_rays']) + '**' if r['lost_rays'] else 0} |")
    return "\n".join(lines) + "\n"


def target_check(doc) -> tuple[str, list[dict]]:
    t = TARGET
    recs = [r for r in doc["records"] if r["dataset"] == t["dataset"] and int(r["size"]) == t["size"]
            and r["units"] == "all" and not r["lost_rays"] and r.get("precision", "single") == "single"]
    lines = [f"### Target check: Blunt Fin {t['size']}², best scheduler, traversal median", ""]
    if not recs:
        return "\n".join(lines + ["Not measured (the study did not include Blunt Fin at 512²).", ""]), []
    best = min(recs, key=lambda r: r["traverse_median_s"])
    sp = {(x["dataset"], x["size"]): x for x in speedups(doc)}.get((t["dataset"], t["size"]))
    rows = [{"what": f"traversal median ({best['label']})", "value": best["traverse_median_s"],
             "target": t["traverse_s"], "ok": best["traverse_median_s"] <= t["traverse_s"],
             "text": f"{best['traverse_median_s']:.3f} s", "goal": f"≤ {t['traverse_s']} s"}]
    if sp:
        rows.append({"what": f"speedup over its own 1-CU run ({sp['label']}, {sp['method']})", "value": sp["speedup"],
                     "target": t["speedup"], "ok": sp["speedup"] >= t["speedup"], "text": f"{sp['speedup']:.2f}×",
                     "goal": f"≥ {t['speedup']}×"})
    else:
        rows.append({"what": "speedup over its own 1-CU run", "value": None, "target": t["speedup"], "ok": None,
                     "text": "not measured", "goal": f"≥ {t['speedup']}×"})
    rows.append({"what": "device mesh bytes per tet", "value": best["bytes_per_tet"], "target": t["bytes_per_tet"],
                 "ok": best["bytes_per_tet"] <= t["bytes_per_tet"], "text": f"{best['bytes_per_tet']:.1f} B",
                 "goal": f"≤ {t['bytes_per_tet']:.0f} B"})
    lines += ["| figure | measured | target | status |", "|---|---|---|---|"]
    for x in rows:
        status = "not measured" if x["ok"] is None else ("met" if x["ok"] else f"missed ({_miss(x)})")
        lines.append(f"| {x['what']} | {x['text']} | {x['goal']} | {status} |")
    return "\n".join(lines) + "\n", rows


def precision_table(doc) -> str:
    """What float64 costs: each configuration measured in both precisions, side by side (`--precision
    single,double`); empty when the study ran one precision."""
    recs = [r for r in doc["records"] if r["units"] == "all"]
    doubles = [r for r in recs if r.get("precision", "single") == "double"]
    if not doubles:
        return ""
    lines = ["### What float64 costs (`--precision double`)", "",
             "Traversal medians (s) of each configuration with float32 and with float64 kernels, measured in the "
             "same study; the ratio is float64 / float32.", "",
             "| dataset | size | configuration | float32 s | float64 s | float64 / float32 | Msteps/s float32 | "
             "Msteps/s float64 |", "|---" * 8 + "|"]
    rank = {d: i for i, d in enumerate(_datasets(doc))}
    for r in sorted(doubles, key=lambda r: (rank[r["dataset"]], int(r["size"]), r["label"])):
        base = r["label"].rsplit("@", 1)[0]
        s = _find(recs, r["dataset"], r["size"], base)
        if s is None:
            continue
        mark = " †" if r.get("contended") or s.get("contended") else ""
        ratio = r["traverse_median_s"] / s["traverse_median_s"]
        lines.append(f"| {_ds_label(doc, r['dataset'])} | {r['size']} | {base} | {_fmt_s(s['traverse_median_s'])} | "
                     f"{_fmt_s(r['traverse_median_s'])} | {ratio:.2f}×{mark} | "
                     f"{s['steps_per_s'] / 1e6:.1f} | {r['steps_per_s'] / 1e6:.1f} |")
    return "\n".join(lines) + "\n"


def _miss(x) -> str:
    v, t = x["value"], x["target"]
    return f"{v / t:.2f}× over" if v > t else f"{t / v:.2f}× short"


def markdown(doc: dict) -> str:
    """tables.md from a results document {meta, datasets, records}."""
    m = doc["meta"]
    dev = m["device"]
    head = ["# vfray scheduler study", "",
            f"Device: {dev['name']} ({dev['platform']}, {dev['device_version']}, driver {dev['driver_version']}), "
            f"{dev['compute_units']} compute units; host CPU: {m['host_cpu']} ({m['host_cpus']} CPUs); "
            f"{', '.join(f'{k} {v}' for k, v in m['packages'].items())}; {m['date']}; "
            f"repeat {m['repeat']} (median of the timed runs after one warm-up); "
            f"load average {m['load_average_start'][0]:.2f} at the start, "
            f"{m['load_average_end'][0]:.2f} at the end.", "",
            "Times are the traversal stage (the scheduler's work: VF-Ray's ray casting) in seconds; kernel builds "
            "and mesh preprocessing are excluded and listed in results.json. ‡ = rays were lost (must never happen); "
            f"† = other processes used more than {CONTENDED_CPU} CPU while it was timed "
            "(`--resume` re-measures it).", ""]
    tc, _ = target_check(doc)
    parts = [
        "\n".join(head),
        pair_table(doc, "VFRay-GPU vs VFRay-CPU-GPU: face vs pixlist, no cache (Table 2)",
                   [(("face", "none"), "face"), (("pixlist", "none"), "pixlist")], BEST_NOTE),
        speedup_table(doc),
        pair_table(doc, "VFRay-Cell vs VFRay-Cell-Pixel: pixlist without and with the face-buffer cache (Table 4)",
                   [(("pixlist", "none"), "pixlist"), (("pixlist", "hash"), "pixlist+hash")], BEST_NOTE),
        pair_table(doc, "VFRay-Cell-Face vs VFRay-Cell-Tile, with the cache (Table 5)",
                   [(("face", "hash"), "face+hash"), (("tile", "hash"), "tile+hash")], BEST_NOTE),
        tc,
        precision_table(doc),
        all_table(doc),
    ]
    return "\n".join(parts)
