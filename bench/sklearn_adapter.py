"""Reference fit of the adapter's regression with scikit-learn, as the paper does it.

Reads train.csv and test.csv written by `physical-agent adapter collect`
(feature columns, then one column per joint; empty fields are missing),
imputes missing values with the training means, fits
MultiOutputRegressor(HistGradientBoostingRegressor(max_iter=500,
learning_rate=0.1, min_samples_leaf=20, early_stopping=True)) and prints
one JSON line: fit time in seconds and the test MAE per joint.
"""

import json
import sys
import time

import numpy as np
import pandas as pd
from sklearn.ensemble import HistGradientBoostingRegressor
from sklearn.impute import SimpleImputer
from sklearn.multioutput import MultiOutputRegressor


def main(data_dir: str, joints: list[str]) -> None:
    train = pd.read_csv(f"{data_dir}/train.csv")
    test = pd.read_csv(f"{data_dir}/test.csv")
    features = [c for c in train.columns if c not in joints]
    started = time.perf_counter()
    imputer = SimpleImputer(strategy="mean")
    x = imputer.fit_transform(train[features].to_numpy())
    model = MultiOutputRegressor(
        HistGradientBoostingRegressor(
            max_iter=500, learning_rate=0.1, min_samples_leaf=20, early_stopping=True
        )
    )
    model.fit(x, train[joints].to_numpy())
    fit_time_s = time.perf_counter() - started
    predicted = model.predict(imputer.transform(test[features].to_numpy()))
    mae = np.abs(predicted - test[joints].to_numpy()).mean(axis=0)
    print(
        json.dumps(
            {
                "fit_time_s": fit_time_s,
                "mae": dict(zip(joints, mae.tolist())),
                "iterations": [int(e.n_iter_) for e in model.estimators_],
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2].split(","))
