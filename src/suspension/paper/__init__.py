"""The paper's Section 5 reproduced: experiment, claims judged by stated criteria, report."""
