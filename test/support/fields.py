"""A small latent linear system for field plants: ``make_plant(dict(LATENT, field_shape=...))``
lifts it into an image of any shape."""

LATENT = {"kind": "linear", "A": [[0.9, -0.2], [0.2, 0.9]], "B": [[1.0], [0.5]], "u_min": -1.0, "u_max": 1.0,
          "dt": 0.1}
