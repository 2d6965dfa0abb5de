"""The ACT network (torch): ``act`` (the model and its loss, ``build_act``, ``build_optimizer``), ``backbone``
(ResNet-18-style CNN + 1x1 projection), ``transformer`` (DETR-style encoder/decoder, CVAE encoder) and
``position_encoding`` (2D/1D sine embeddings). Import the modules directly; this package imports nothing."""
