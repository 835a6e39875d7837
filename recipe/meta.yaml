# A conda-forge-style recipe (conda-build / rattler-build's meta.yaml format) for omm_coreshell with
# its compiled OpenMM plugin, built against conda-forge's openmm.  Build from the repository root:
#   conda build recipe/            (or: rattler-build build --recipe recipe/)
# The plugin's kernel library goes to $PREFIX/lib/plugins and libOmmCoreShell to $PREFIX/lib, where
# conda-forge's OpenMM plugins (openmm-torch, openmm-plumed) put theirs; `import openmm` loads it.
# An OpenMM plugin loads only with the OpenMM it was compiled against, so the run requirement is
# pinned to the build's openmm version (pin_compatible, x.x.x); pyproject.toml's openmm pin must name
# the same version (the build stops otherwise).
{% set pyproject = load_file_data("pyproject.toml") %}
{% set version = pyproject["project"]["version"] %}
{% set openmm_version = "8.6.1" %}

package:
  name: omm-coreshell
  version: {{ version }}

source:
  path: ..

build:
  number: 0
  skip: true  # [not linux]
  script:
    - {{ PYTHON }} -m pip install . --no-deps --no-build-isolation -vv -Ccmake.define.SHELLFORCE_REQUIRED=ON
  entry_points:
    - omm-coreshell = omm_coreshell.cli.main:entry_point

requirements:
  build:
    - {{ compiler('cxx') }}
    - {{ stdlib('c') }}
    - cmake >=3.18
    - ninja
    - swig >=4.3
  host:
    - python
    - pip
    - scikit-build-core >=0.10
    - numpy
    - openmm {{ openmm_version }}
  run:
    - python
    - {{ pin_compatible('openmm', min_pin='x.x.x', max_pin='x.x.x') }}
    - numpy >=1.24
    - mdtraj >=1.9.9
    - pandas >=2.0
    - matplotlib-base >=3.7
    - tqdm >=4.60
    - scipy >=1.10
    - tomli >=2.0  # [py<311]

test:
  source_files:
    - scripts/check_install.py
  requires:
    - pip
  imports:
    - omm_coreshell
  commands:
    - omm-coreshell --help
    # the plugin loads, a small run works, plain OpenMM reads its system.xml with the same energy
    - python scripts/check_install.py

about:
  summary: A thin cylindrical shell compressed over a rigid core, simulated in OpenMM
  license: MIT
  license_file: LICENSE
