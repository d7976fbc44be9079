# The manual: `make docs` builds it into build/site with every internal link and anchor
# checked (strict: a warning fails the build). The reference pages are generated from the
# registries by scripts/mkdocs_reference.py.
site_name: forcehil
site_description: A hardware-in-the-loop test harness for force-control drive firmware over CAN
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
hooks:
  - scripts/mkdocs_reference.py
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  links:
    not_found: warn
nav:
  - Home: index.md
  - Running scenarios and suites: running.md
  - The pytest plugin: pytest-plugin.md
  - Traces: trace.md
  - The tick and the bus: drive-and-bus.md
  - Real drives: hardware.md
  - Flashing and keys: flashing.md
  - SIL, wall-clock mode and benchmarks: benchmarks.md
  - Faults and fuzzing: faults.md
  - E2E-protected control frames: e2e.md
  - Security and keys: security.md
  - Beyond one machine: scale-out.md
  - The vcan VM: vm.md
  - Designing the parameters: design.md
  - Architecture: architecture.md
  - Reference:
      - Spec kinds and signals: reference/specs.md
      - Drive parameters: reference/params.md
      - Trace topics and schemas: reference/trace.md
