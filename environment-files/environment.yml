# conda env create -f environment-files/environment.yml ; same versions as requirements.txt
name: hlcreep
channels: [conda-forge]
dependencies:
  - python=3.11
  - numpy=2.4.6
  - numba=0.68.1
  - scipy=1.17.1
  - xarray=2026.9.0
  - pandas=3.1.2
  - netcdf4=1.7.5
  - dask=2026.11.0
  - matplotlib=3.11.2
  - pyyaml=6.0.4
  - snakemake=9.27.1
  - snakemake-executor-plugin-slurm=2.8.0
  - jsonschema=4.26.0
  - distributed=2026.11.0
  - compliance-checker=6.1.0
  - cf-units=3.3.1
  - snakefmt=2.1.0
  - black=26.12.0
  - psutil=7.2.2
  - pytest=9.2.0
  - pytest-xdist=3.8.0
  - pygments=2.21.1
  - sphinx=9.0.4
  - pydata-sphinx-theme=0.24.0
  - numpydoc=1.11.0
  - myst-parser=5.2.0
  - sphinx-gallery=0.22.1
  - pip
  - pip:
      - -e ..
