"""Online optimal-slip estimator: (slip, friction) reconstruction, MC-dropout MLP, least-squares baseline."""
