"""compare.py BEFORE AFTER: two capture.sh folders hold the same runs (the timeseries
tables equal by pyarrow, the summaries equal) and byte-identical modelDescriptions.
Prints one line per run and per modelDescription; exit 1 on any difference.

A Python FMU's guid is the hash of the sources it ships (fmus/python_fmu.py), so it
changes with any edit to them; compare such a file without its guid to see whether
anything else changed."""
import json
import sys
from pathlib import Path
import pyarrow.parquet as pq
a, b = Path(sys.argv[1]), Path(sys.argv[2])
bad = 0
for run in sorted(p.name for p in a.iterdir() if (p / "summary.json").exists()):
    ta, tb = pq.read_table(a / run / "timeseries.parquet"), pq.read_table(b / run / "timeseries.parquet")
    same_t = ta.equals(tb)
    sa, sb = json.loads((a / run / "summary.json").read_text()), json.loads((b / run / "summary.json").read_text())
    same_s = sa == sb
    print(f"{run}: timeseries {'equal' if same_t else 'DIFFER'} ({ta.num_rows} rows, {ta.num_columns} cols), summary {'equal' if same_s else 'DIFFER'}")
    bad += (not same_t) + (not same_s)
for f in sorted((a / "md").iterdir()):
    g = b / "md" / f.name
    ok = g.exists() and f.read_bytes() == g.read_bytes()
    print(f"md {f.name}: {'identical' if ok else 'DIFFER'}")
    bad += not ok
print("ALL EQUAL" if not bad else f"{bad} DIFFERENCES")
sys.exit(1 if bad else 0)
