"""The bundled specs and scenarios (package data): `lexstack.runtime.loading.bundled_specs_dir()` finds them."""
