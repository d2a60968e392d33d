"""numpydoc with its docstring template compiled once a process instead of once a docstring.

numpydoc's ``get_doc_object`` builds a new Jinja2 environment and compiles its template for
every docstring (and again for every signature): measured 25 s of a 60 s single-process build
of this site. Its ``setup`` takes the function to use as an argument (``get_doc_object_``);
this extension hands it one that reuses the compiled template and is otherwise numpydoc's.
"""

from __future__ import annotations

import functools
import os
from typing import Any

from jinja2 import FileSystemLoader
from jinja2.sandbox import SandboxedEnvironment
from numpydoc import docscrape_sphinx, numpydoc
from sphinx.jinja2glue import BuiltinTemplateLoader

_TEMPLATES = os.path.join(os.path.dirname(docscrape_sphinx.__file__), "templates")


@functools.cache
def _template(builder: Any) -> Any:
    # the same loaders as numpydoc.docscrape_sphinx.get_doc_object
    if builder is not None:
        loader: Any = BuiltinTemplateLoader()
        loader.init(builder, dirs=[_TEMPLATES])
    else:
        loader = FileSystemLoader([_TEMPLATES])
    return SandboxedEnvironment(loader=loader).get_template("numpydoc_docstring.rst")


def get_doc_object(
    obj: Any, what: str | None = None, doc: Any = None, config: Any = None, builder: Any = None
) -> Any:
    """numpydoc's ``get_doc_object`` with a cached template (same arguments)."""
    config = {} if config is None else config
    config["template"] = _template(builder)
    return docscrape_sphinx.get_doc_object_orig(
        obj,
        what=what,
        doc=doc,
        config=config,
        class_doc=docscrape_sphinx.SphinxClassDoc,
        func_doc=docscrape_sphinx.SphinxFunctionDoc,
        obj_doc=docscrape_sphinx.SphinxObjDoc,
    )


def setup(app: Any) -> dict[str, Any]:
    metadata = numpydoc.setup(app, get_doc_object_=get_doc_object)
    return {**metadata, "parallel_read_safe": True, "parallel_write_safe": True}
