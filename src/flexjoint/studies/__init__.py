"""Studies: parameter sampling, the chunked runner and Monte Carlo."""
