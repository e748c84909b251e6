# Targets that gather the products; `snakemake --report report.html` captions every figure.


def all_products():
    products = list(FIGURES)
    for protocol in ("creep", "startup", "first_activation", "flow_curve"):
        if POINTS[protocol]:
            products.append(f"results/cubes/{protocol}.nc")
    if POINTS["creep"]:
        products.append("results/analysis/creep_features.nc")
        products.append("results/analysis/fits.nc")
    if POINTS["startup"]:
        products.append("results/analysis/startup_features.nc")
    return products


rule cubes:
    input:
        [f"results/cubes/{p}.nc" for p in CUBE_DIMS if POINTS[p]],
