//! The embedding model itself: all-MiniLM-L6-v2 on candle.

use super::fnv::fnv1a;
use anyhow::{Context, Result, bail};
use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::bert::{BertModel, Config};
use std::path::Path;
use tokenizers::{PaddingParams, Tokenizer, TruncationParams};

/// Word pieces the model reads (sentence-transformers' setting for it).
const MAX_TOKENS: usize = 256;

/// Texts embedded together.
const BATCH: usize = 16;

/// The model's files in `dir`.
const FILES: [&str; 3] = ["config.json", "tokenizer.json", "model.safetensors"];

/// A loaded sentence embedder.
pub struct Embedder {
    model: BertModel,
    tokenizer: Tokenizer,
    /// Identifies the weights, for the index cache's key.
    pub fingerprint: u64,
}

impl Embedder {
    /// Loads the model from `dir`, or says which file is missing or broken.
    pub fn load(dir: &Path) -> Result<Self> {
        for f in FILES {
            if !dir.join(f).is_file() {
                bail!(
                    "no {f} in {} (run scripts/fetch-model, or point CORRAL_MODEL_DIR at the model)",
                    dir.display()
                );
            }
        }
        let config_text = std::fs::read_to_string(dir.join("config.json"))?;
        let config: Config = serde_json::from_str(&config_text)
            .with_context(|| format!("{}: not a BERT config", dir.join("config.json").display()))?;
        let mut tokenizer = Tokenizer::from_file(dir.join("tokenizer.json"))
            .map_err(|e| anyhow::anyhow!("{}: {e}", dir.join("tokenizer.json").display()))?;
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: MAX_TOKENS,
                ..Default::default()
            }))
            .map_err(|e| anyhow::anyhow!("tokenizer truncation: {e}"))?;
        tokenizer.with_padding(Some(PaddingParams::default()));
        let weights = std::fs::read(dir.join("model.safetensors"))?;
        // The cache key needs to tell models apart, not to checksum 90 MB:
        // the config, the vocabulary, the size and both ends of the weights
        // (the front holds the tensor table) do.
        let edge = weights.len().min(1 << 20);
        let vocab = std::fs::read(dir.join("tokenizer.json"))?;
        let fingerprint = fnv1a(&[
            config_text.as_bytes(),
            &vocab,
            &(weights.len() as u64).to_le_bytes(),
            &weights[..edge],
            &weights[weights.len() - edge..],
        ]);
        let vb = VarBuilder::from_buffered_safetensors(weights, DType::F32, &Device::Cpu)
            .with_context(|| format!("{}: not a safetensors file", dir.display()))?;
        let model = BertModel::load(vb, &config)
            .with_context(|| format!("{}: weights do not fit the config", dir.display()))?;
        Ok(Self {
            model,
            tokenizer,
            fingerprint,
        })
    }

    /// Unit-length embeddings of `texts`, one row of 384 values each.
    pub fn embed(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>> {
        let mut out = Vec::with_capacity(texts.len());
        for batch in texts.chunks(BATCH) {
            let enc = self
                .tokenizer
                .encode_batch(batch.to_vec(), true)
                .map_err(|e| anyhow::anyhow!("tokenizing: {e}"))?;
            let rows = |f: &dyn Fn(&tokenizers::Encoding) -> &[u32]| -> Result<Tensor> {
                let v: Vec<Tensor> = enc
                    .iter()
                    .map(|e| Tensor::new(f(e), &Device::Cpu))
                    .collect::<candle_core::Result<_>>()?;
                Ok(Tensor::stack(&v, 0)?)
            };
            let ids = rows(&|e| e.get_ids())?;
            let types = rows(&|e| e.get_type_ids())?;
            let mask = rows(&|e| e.get_attention_mask())?;
            let hidden = self.model.forward(&ids, &types, Some(&mask))?;
            // Mean over the real (unpadded) tokens, then unit length.
            let m = mask.to_dtype(DType::F32)?.unsqueeze(2)?;
            let sum = hidden.broadcast_mul(&m)?.sum(1)?;
            let mean = sum.broadcast_div(&m.sum(1)?)?;
            let norm = mean.sqr()?.sum_keepdim(1)?.sqrt()?;
            let unit = mean.broadcast_div(&norm)?;
            out.extend(unit.to_vec2::<f32>()?);
        }
        Ok(out)
    }
}
