"""Tools around the compiler: verification against Monte Carlo (verify, with
verify_options, verify_stats and verify_report; simulate), the linearised
baseline (linearise), plots (plot) and the basis report (basis_report).
"""
