site_name: t3kr-pin
site_description: Model, simulate and control the T3KR parallel robot in pick-and-throw
strict: true
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Commands: commands.md
  - Reproducing the paper: results.md
  - Studies: studies.md
  - Throughput and landing frontier: frontier.md
  - Assumptions and the model: assumptions.md
  - Trajectories and planners: trajectories.md
  - Using the library: use.md
  - Your robot in a scenario: robots.md
  - Viewer and notebooks: viewer.md
  - Layout and layers: layout.md
  - Speed: speed.md
  - MuJoCo: mujoco.md
  - Controllers in C: c_export.md
  - Identification: identification.md
  - Notebooks:
      - The model: notebooks/01_model.ipynb
      - The controllers: notebooks/02_controllers.ipynb
      - The throw: notebooks/03_throw.ipynb
      - Any loaded robot: notebooks/04_any_robot.ipynb
      - Your robot throwing: notebooks/05_your_robot.ipynb
  - Developing: development.md
  - API reference: api.md
plugins:
  - search
  # the notebooks are executed at every build (their outputs are never stale) and shown with them;
  # an error in a cell fails the build. CI sets T3KR_DOCS_EXECUTE=false right after the test run has
  # executed them in place on the same commit (pytest --nbmake --overwrite), so they do not run twice
  - mkdocs-jupyter:
      execute: !ENV [T3KR_DOCS_EXECUTE, true]
      allow_errors: false
      include_source: true
      cache: false  # its cache keys on the notebook alone: a code change would show stale outputs
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # the docstrings give units and frames in words, not type annotations, and document
            # related parameters together ("q, qd, tau: ..."), which griffe would flag
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
