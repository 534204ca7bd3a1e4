"""The paper's compensator: Riccati DEs, design, stability, the per-step runtime and its compiled step."""
