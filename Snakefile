# hlcreep: the Hébraud–Lequeux creep study of Liu, Martens & Barrat (PRL 2018).
#
#   snakemake -j2                               every figure of the paper + figX + fits
#   snakemake -j2 results/figures/fig2a.pdf     only what fig2a needs
#   snakemake --configfile config/test.yaml -j2 the tiny CI configuration
#   snakemake --report report.html              captioned report of the figures
#
# The default profile (workflow/profiles/default) is picked up automatically through
# the link profiles -> workflow/profiles (Snakemake searches profiles/default next to
# a root Snakefile, workflow/profiles/default only next to workflow/Snakefile).

import os

from snakemake.utils import min_version

min_version("9.0")


# The paper's config, unless --configfile is given: then that file *replaces* it
# (Snakemake would otherwise deep-merge the two and run the paper's scenes too).
if not workflow.overwrite_configfiles:

    configfile: os.path.join(workflow.basedir, "config", "config.yaml")


include: "workflow/rules/common.smk"
include: "workflow/rules/warmup.smk"
include: "workflow/rules/runs.smk"
include: "workflow/rules/cubes.smk"
include: "workflow/rules/analysis.smk"
include: "workflow/rules/scenes.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/fits.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/benchmarks.smk"


report: "workflow/report/workflow.rst"


rule all:
    default_target: True
    input:
        PLAN.products(),
