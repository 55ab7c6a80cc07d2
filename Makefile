# offnao: two commands set up a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench install clean browser

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test,report]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/offnao demo --out out

# The end-to-end browser test needs Debian's chromium; install it where apt exists (as root).
browser:
	@command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ] || \
	  { if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	      echo "installing chromium with apt-get for the browser test"; \
	      apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	    else echo "no apt-get (or not root): the browser test will skip"; fi; }

test: $(STAMP) browser
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/offnao bench

# Mutation testing of filters/, behaviour/ and replay/core/ against their fast unit tests
# ([tool.mutmut] in pyproject.toml, docs/testing.md). mutmut works on a copy in ./mutants/
# (git-ignored; delete it to start from scratch) with one worker: the machine is shared.
.PHONY: mutate
mutate: $(STAMP)
	$(BIN)/mutmut run --max-children 1
	$(BIN)/mutmut export-cicd-stats
	$(BIN)/python -c "import json; s = json.load(open('mutants/mutmut-cicd-stats.json')); \
	  print({k: s[k] for k in ('killed', 'survived', 'timeout', 'suspicious', 'no_tests', 'total')}); \
	  print(f\"score killed / (killed + survived) = {s['killed'] / max(1, s['killed'] + s['survived']):.1%}\")"
	$(BIN)/mutmut results

clean:
	rm -rf $(VENV) out .pytest_cache
