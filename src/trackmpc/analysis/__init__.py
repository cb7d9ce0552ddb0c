"""What is measured with the simulator: experiments, campaigns, tuning, fault studies,
the error budget, the calibration ledger, benchmarks and open-loop replay of logs."""
