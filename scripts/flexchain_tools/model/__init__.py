"""The model's inputs: its parameters (model_settings, read from inputs/model.settings), the presets
and their time steps, a heap case and the containers that follow from it (heap_case), the chains
(chain_builder), the pour's rough base and the wall meshes. It may import core only."""
