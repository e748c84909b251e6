# Targets that gather the products; `snakemake --report report.html` captions every figure.


rule cubes:
    input:
        [PLAN.path(f"cube:{p}") for p in PROTOCOLS if PLAN.points[p]],
