# CLIP from local weights (vista.semantic.encoders.clip); weights are never downloaded.
# Dense features: MaskCLIP value embeddings of the last block (see the module docstring).
name: clip              # image side
text: clip              # text side (same model)
path: ???               # transformers: a CLIPModel save_pretrained directory (with tokenizer files);
                        # open_clip: a checkpoint file. Missing -> FileNotFoundError naming it.
backend: transformers   # transformers | open_clip (needs open_clip_torch + torchvision)
model_name: null        # open_clip architecture, e.g. ViT-B-16
short_side: null        # input short side in pixels (null: the model's image_size)
batch_size: 8           # images per forward pass
