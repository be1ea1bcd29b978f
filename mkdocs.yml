# The documentation site: pip install '.[docs]' && mkdocs build --strict (or mkdocs serve to browse it).
site_name: tabular-fdiv
site_description: Exact analysis of imitation learning as f-divergence minimisation (Ke et al., WAFR 2020)
docs_dir: docs
site_dir: site
strict: true
# the tutorials' code blocks marked exec="on" run when the site is built (markdown-exec); a block that fails
# (an exception, a non-zero exit) is a warning, so the strict build fails; docs/hooks.py sets their environment
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
theme:
  name: material
  font: false  # the system's fonts: the site loads nothing from elsewhere
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
plugins:
  - search
  - markdown-exec
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [".", "cli"]
          options:
            docstring_style: google
            docstring_options:
              # the code documents grouped arguments as "p, q: ..." (one line for a pair): not an error
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_if_no_docstring: false
            merge_init_into_class: true
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Tutorials:
      - Your own MDP from JSON: tutorials/own-mdp.md
      - "FrozenLake: which divergence picks which policy": tutorials/frozenlake.md
      - Certify an optimum: tutorials/certify.md
      - Reproduce the paper: tutorials/reproduce.md
  - User guide:
      - Commands: guide/commands.md
      - Problems and the JSON format: guide/problems.md
      - Divergences and conventions: guide/divergences.md
      - Optima and certificates: guide/optima.md
      - Exact at scale: guide/scale.md
      - "Extending: divergences, factories, estimators": extending.md
  - The paper:
      - Every claim and figure: reproduce/index.md
      - "H1: global optima": reproduce/h1.md
      - "H2: estimation": reproduce/h2.md
      - "H3: landscapes": reproduce/h3.md
      - The appendix, checked: reproduce/appendix.md
      - "MuJoCo (section 6.2)": mujoco.md
  - Benchmarks: benchmarks.md
  - API reference: api.md
  - Layout: layout.md
