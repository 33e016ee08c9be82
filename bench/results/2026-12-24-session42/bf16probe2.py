import sys, time, torch
sys.path.insert(0, "/work/main/training")
from fuser_train.export import load_model
from fuser_train.losses import total_loss
from fuser_train.pipeline import BatchStream, SequenceSource
from fuser_train.synth import settings_generator
from fuser_train.precision import bf16_products
torch.set_num_threads(int(sys.argv[1]))
model, _ = load_model("/work/main/models/fuser_small_prior.safetensors"); model.train()
cfg = model.cfg
src = SequenceSource(settings_generator("{}"), 8, 8, 5, 8, 4)
stream = iter(BatchStream(src, 4, cfg.voxel, cfg.levels, None, 11))
batches = [next(stream) for _ in range(3)]
def run(on):
    ts, ls = [], []
    with bf16_products(on):
        for b, tg in batches:
            t0 = time.time()
            out = model(b); parts = total_loss(out, tg, 0.3, 0.05, 0.5, 0.5)
            model.zero_grad(set_to_none=True); parts["loss"].backward()
            ts.append(time.time() - t0); ls.append(float(parts["loss"]))
    return ts, ls
for on in (False, True, False, True):
    ts, ls = run(on)
    print("bf16" if on else "fp32", "step s", [round(t, 2) for t in ts], "sum %.2f" % sum(ts), "loss", [round(l, 4) for l in ls], flush=True)
