"""The paper's two scenarios (TOML files), shipped as package data and loaded by name (``load_scenario("scenario1")``)."""
