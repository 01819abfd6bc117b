"""A trained model folder as an MLflow Model (the pyfunc flavor): the folder is the model's one artifact,
and two names, "module:attribute", say which seepp function loads it and which runs it.

    model = mlflow.pyfunc.load_model("models:/seepp-ocr/latest")
    readings = model.predict(frames)              # OcrReader.read(frames)
    reader = model.unwrap_python_model().model    # the seepp object itself

Loading needs seepp importable (this clone's venv); the model's requirements name the torch and numpy it
was trained with. Named, not imported here: this module sits below the model families.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import mlflow.pyfunc


def named(name: str):
    """The object "package.module:Class.attribute" names."""
    module, _, attributes = name.partition(":")
    found = importlib.import_module(module)
    for attribute in attributes.split("."):
        found = getattr(found, attribute)
    return found


class FolderModel(mlflow.pyfunc.PythonModel):
    """`load(folder)` gives the model; `predict(input)` is `call(model, input)`, or `call(model, **input)`
    for a dict of keyword arguments."""

    _skip_type_hint_validation = True  # MLflow's switch: these take any input, so there is no schema to check

    def __init__(self, load: str, call: str):
        self.load, self.call = load, call

    def load_context(self, context):
        self.model = named(self.load)(Path(context.artifacts["model"]))

    def predict(self, context, model_input, params=None):
        call = named(self.call)
        return call(self.model, **model_input) if isinstance(model_input, dict) else call(self.model, model_input)
