"""`hil design`: the nominal parameters (Mn_rfob, Mn_dob, the lead of eq. 21, ...) chosen for
ranges of plant and environment on the sampled-data model, beside the paper's rule.

    spec    design files (TOML), checked like scenario files
    batch   the sampled-data model of hil.analysis.model, vectorized over parameter sets
    method  worst case over the ranges, the optimizer, the stability boundary in Mn_rfob
    output  the parameter table, scenario, sweep, worst-case suite, report and figures
    verify  --verify: the sweep as a SIL Monte Carlo against the model's predictions

docs/design.md describes the method.
"""
