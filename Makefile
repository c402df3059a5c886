VENV   := .venv
PYTHON := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test formal install clean

# The venv is byte-compiled after pip, on every core (compileall -j 0) rather than file by
# file as pip does: where PYTHONDONTWRITEBYTECODE is set, as on these machines, nothing else
# would write the .pyc files, and every process would compile its imports again.
# --no-build-isolation: cornerpipe's editable build runs on the setuptools the line before
# installs (pyproject.toml's build requirement), not in a fresh environment of its own.
$(STAMP): pyproject.toml
	test -x $(PYTHON) || python3 -m venv $(VENV)
	$(PYTHON) -m pip install --quiet --no-compile --upgrade pip 'setuptools>=77'
	$(PYTHON) -m pip install --quiet --no-compile --no-build-isolation -e '.[all,test]'
	$(PYTHON) -m compileall -q -j 0 $(VENV)/lib
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PYTHON) -m cornerpipe.demo

# compileall: cornerpipe's own modules byte-compiled once, for the same reason as the install's
# (an editable install leaves them in src/), rather than in each of the suite's processes.
test: $(STAMP)
	$(PYTHON) -m ruff check src tests benchmarks
	$(PYTHON) -m compileall -q src
	$(PYTHON) -m pytest -q -n 2 --dist loadgroup --no-loadscope-reorder

formal: $(STAMP)
	$(PYTHON) -m cornerpipe.formal

clean:
	rm -rf $(VENV) out
