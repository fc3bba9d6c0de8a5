"""What a plan leaves on disk: plan folder, report, plots, comparison, atomic writes; plans nothing."""
