site_name: jaxcalli
site_description: Handwriting to jerk-optimal, flyable trajectories for calligraphy drones, in JAX
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Architecture: ARCHITECTURE.md
  - Examples:
      - Gradient check: examples/gradient-check.md
      - Batched planning: examples/batched-planning.md
  - API by stage:
      - 1. Pipeline and options: api/pipeline.md
      - 2. Handwriting in: api/sources.md
      - 3. Turning points, layout, path: api/path.md
      - 4. Spline and QP: api/qp.md
      - 5. Re-segmentation: api/timing.md
      - 6. Batches: api/batched.md
      - 7. Trajectory file: api/trajectory.md
      - 8. Flight simulation: api/sim.md
      - 9. Exports: api/export.md
  - Stats keys: stats.md
  - Limits on inputs: limits.md
  - Exports: export.md
  - Handwriting pad: pad.md
  - Batch runs: batch.md
exclude_docs: |
  notes/
  pad_screenshot.py
  griffe_roles.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            extensions:
              - docs/griffe_roles.py
