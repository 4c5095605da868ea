# uavsim: the two commands.
#   make run   - build the server in release mode and run it on 127.0.0.1:50051
#   make test  - install everything the tests need (a venv in .venv) and run
#                every Rust and Python test
# Everything else here is a helper of those two.

VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
CARGO ?= cargo
ARGS ?=

.PHONY: run test test-rust test-python build-debug browser venv fmt lint bench clean

run:
	$(CARGO) run --release -p uavsim-server -- $(ARGS)

test: test-rust test-python

test-rust: venv
	$(CARGO) test --workspace --features uavsim-client/tls

# Debug binaries the Python tests start (the server, the Rust example agents).
build-debug:
	$(CARGO) build -p uavsim -p uavsim-server -p uavsim-client --bins --examples

venv: $(VENV)/.installed $(VENV)/.native-installed

$(VENV)/.installed: clients/python/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q -e './clients/python[torch,test]'
	touch $@

# The native unary transport (uavsim.Client(transport="native")) and the
# sim's pilot and Bezier curve (uavsim.pilot): a pyo3 extension that maturin builds (about 2 minutes from scratch on 2 cores),
# kept in target/native so that a rebuild reuses it.
NATIVE_SRC := clients/python/native/Cargo.toml clients/python/native/Cargo.lock \
	clients/python/native/pyproject.toml $(wildcard clients/python/native/src/*.rs) \
	sim/Cargo.toml $(wildcard sim/src/*.rs) $(wildcard sim/src/*/*.rs)
$(VENV)/.native-installed: $(VENV)/.installed $(NATIVE_SRC)
	CARGO_TARGET_DIR=$(CURDIR)/target/native $(PIP) install -q ./clients/python/native
	touch $@

# Headless Chromium and ChromeDriver for the web viewer's browser test
# (tests/test_viewer_browser.py), from Debian's packages; installed only as
# root with apt-get (elsewhere that test skips, and fails under CI).
browser:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
			--no-install-recommends chromium chromium-driver >/dev/null; \
	else echo "note: chromium/chromedriver missing and not installable here: the browser test skips"; fi

test-python: venv build-debug browser
	UAVSIM_SERVER_BIN=$(CURDIR)/target/debug/uavsim-server $(VENV)/bin/pytest clients/python/tests tests bench -q

fmt:
	$(CARGO) fmt --all

# ruff's settings (the rules, the excluded generated stubs) are in ruff.toml.
lint: $(VENV)/.installed
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets --features uavsim-client/tls -- -D warnings
	$(CARGO) fmt --manifest-path clients/python/native/Cargo.toml -- --check
	CARGO_TARGET_DIR=$(CURDIR)/target/native $(CARGO) clippy --manifest-path clients/python/native/Cargo.toml --release -- -D warnings
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: venv
	$(CARGO) build --release -p uavsim -p uavsim-server -p uavsim-client --bins --examples
	$(PY) bench/run.py

clean:
	$(CARGO) clean
	rm -rf $(VENV)
