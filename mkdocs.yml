# The docs site: `make docs-site` (mkdocs build --strict into site/). The env pages (docs/envs/) are
# generated from the envs by `make docs-envs`; the API reference from the docstrings by mkdocstrings.
site_name: vfl-env
site_description: Vision-based follow-the-leader as Gymnasium and PettingZoo environments
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    scheme: default
exclude_docs: |
  _hooks/
  freshness.json
  learning/runs/
  *.py
hooks:
  - docs/_hooks/links.py
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - attr_list
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            extensions:
              - docs/_hooks/griffe_rst.py:RstToMarkdown
            show_root_heading: true
            show_source: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2
nav:
  - Home: index.md
  - Environments:
      - FollowTheLeader-v1: envs/single.md
      - VectorEnv: envs/vector.md
      - PettingZoo ParallelEnv: envs/parallel.md
      - FormationVectorEnv: envs/formation_vector.md
  - Guides:
      - Bring your own follower: policies.md
      - Clients: clients.md
      - Ray RLlib: rllib.md
  - Model:
      - The model: model.md
      - Errata: errata.md
      - The baselines: baselines.md
      - Architecture: architecture.md
  - Results:
      - Benchmark: benchmark/README.md
      - Under the reality gap: benchmark/robustness/README.md
      - Over training seeds: learning/README.md
      - On the training distribution: learning/in-distribution.md
      - In chains of 3 and 5: learning/chains.md
      - The hyperparameter search: learning/search.md
      - The paper's Sec. V: reproduce/README.md
      - The paper's claims: reproduce/claims/README.md
      - Throughput: bench/README.md
      - Profile: bench/PROFILE.md
      - Soak: soak/README.md
  - Bad inputs:
      - Envs: bad-inputs.md
      - CLI and files: bad-inputs-cli.md
      - A hostile sweep: bad-inputs-sweep.md
  - API reference:
      - vfl_env: api/vfl_env.md
      - baselines: api/baselines.md
      - agents: api/agents.md
