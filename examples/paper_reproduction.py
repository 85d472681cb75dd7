"""Reproduce the paper's Section 4 (same as `tdcac-arm paper --out DIR`).

    python examples/paper_reproduction.py [DIR]
"""
import json
import sys

from tdcac_arm.paper import run_paper

out = sys.argv[1] if len(sys.argv) > 1 else "paper_out"
result = run_paper(out)  # a frozen PaperResult; to_dict() is paper.json's content
d = result.to_dict()
print(json.dumps({k: d[k] for k in ("coulomb_friction_N", "tdc_max_error_mm",
                                    "tdcac_max_error_mm", "gamma_rad_s",
                                    "reading_that_reproduces_table2")}, indent=2))
print(f"report: {out}/report.md")
