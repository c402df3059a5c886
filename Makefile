VENV   := .venv
PYTHON := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test formal install clean

# Python writes the .pyc files of the modules a process imports: PYTHONDONTWRITEBYTECODE, which
# these machines set, is not passed to the commands below, or every one of the suite's processes
# would compile its imports again. pip installs without compiling (--no-compile), so that only
# the modules something imports are compiled, once, by the first process that imports them.
# --no-build-isolation: cornerpipe's editable build runs on the setuptools the line before
# installs (pyproject.toml's build requirement), not in a fresh environment of its own.
unexport PYTHONDONTWRITEBYTECODE

$(STAMP): pyproject.toml
	test -x $(PYTHON) || python3 -m venv $(VENV)
	$(PYTHON) -m pip install --quiet --no-compile --upgrade pip 'setuptools>=77'
	$(PYTHON) -m pip install --quiet --no-compile --no-build-isolation -e '.[all,test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PYTHON) -m cornerpipe.demo

test: $(STAMP)
	$(PYTHON) -m ruff check src tests benchmarks
	$(PYTHON) -m pytest -q -n 2 --dist loadgroup --no-loadscope-reorder

formal: $(STAMP)
	$(PYTHON) -m cornerpipe.formal

clean:
	rm -rf $(VENV) out
