"""PyTorch's answer for test_torch.cpp: reads a case (architecture, parameters under PyTorch's
names, sequences, labels, weights, Adam settings) as JSON, builds torch.nn.LSTM / GRU
(bidirectional when asked) + Linear + sigmoid in float64, and prints as JSON the head's input
(the last layer's h_n, forward then backward), the logits, the probabilities, the gradients of
the weighted BCE and the parameters after adam_steps clipped Adam steps on that batch."""
import json
import sys

import torch

torch.set_num_threads(1)
case = json.load(open(sys.argv[1]))
arch = case["architecture"]
rnn_type = {"lstm": torch.nn.LSTM, "gru": torch.nn.GRU}[arch["cell"]]
rnn = rnn_type(input_size=arch["inputs"], hidden_size=arch["hidden"], num_layers=arch["layers"],
               batch_first=True, bidirectional=arch["bidirectional"]).double()
directions = 2 if arch["bidirectional"] else 1
head = torch.nn.Linear(arch["hidden"] * directions, 1).double()

params = {}
with torch.no_grad():
    for name, value in case["parameters"].items():
        target = head.weight if name == "head.weight" else head.bias if name == "head.bias" else getattr(rnn, name)
        tensor = torch.tensor(value, dtype=torch.float64).reshape(target.shape)
        target.copy_(tensor)
        params[name] = target

x = torch.tensor(case["sequences"], dtype=torch.float64)  # batch x time x features, normalised
y = torch.tensor(case["labels"], dtype=torch.float64)
w = torch.tensor(case["weights"], dtype=torch.float64)

_, state = rnn(x)
h_n = state[0] if arch["cell"] == "lstm" else state
last = h_n[-directions:]  # the last layer's directions
features = torch.cat([last[d] for d in range(directions)], dim=1)
logits = head(features).squeeze(1)
probs = torch.sigmoid(logits)
loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, y, weight=w)

optimiser = torch.optim.Adam(list(rnn.parameters()) + list(head.parameters()), lr=case["learning_rate"])
optimiser.zero_grad()
loss.backward()
grads = {name: p.grad.detach().reshape(-1).tolist() for name, p in params.items()}
for step in range(case["adam_steps"]):
    if step > 0:
        optimiser.zero_grad()
        h = rnn(x)[1]
        h = (h[0] if arch["cell"] == "lstm" else h)[-directions:]
        out = head(torch.cat([h[d] for d in range(directions)], dim=1)).squeeze(1)
        torch.nn.functional.binary_cross_entropy_with_logits(out, y, weight=w).backward()
    torch.nn.utils.clip_grad_norm_(list(params.values()), case["clip_norm"])
    optimiser.step()
after = {name: p.detach().reshape(-1).tolist() for name, p in params.items()}

json.dump({"features": features.detach().tolist(), "logits": logits.detach().tolist(),
           "probabilities": probs.detach().tolist(), "loss": loss.item(), "gradients": grads,
           "after_step": after}, sys.stdout)
