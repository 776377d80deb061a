"""The weightlessness (WM) network: config, model, loss, training loop, metrics, prediction,
export and stateful inference. See ``docs/wm.md``.

Entry points: :func:`wmtrain.wm.fit.fit`, :func:`wmtrain.wm.predict.predict_dataset`,
:func:`wmtrain.wm.export.export_model`, :class:`wmtrain.wm.inference.WMInference`,
:func:`wmtrain.wm.checkpoint.load_bundle`, :class:`wmtrain.wm.config.WMConfig`.
"""
