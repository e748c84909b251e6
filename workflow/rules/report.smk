# Targets that gather the products; `snakemake --report report.html` captions every figure.


rule cubes:
    input:
        [f"results/cubes/{p}.nc" for p in CUBE_DIMS if POINTS[p]],
