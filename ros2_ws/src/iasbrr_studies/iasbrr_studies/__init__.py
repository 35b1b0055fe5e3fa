"""Studies across many runs: bag analysis and reports (`analysis`), the controller comparison of
Table I (`compare`), gain tuning (`tuning`), the robustness gate (`robustness`) and the learning
study (`learning_study`); `cases` holds the tasks and gain sets they share."""
