//! The endpoints Corral knows by name (`--llm-preset`), and the context to
//! assume for a server that does not report one.

/// The context assumed when neither the settings nor the server say.
pub const DEFAULT_CONTEXT: u32 = 8192;

/// An endpoint Corral knows by name (`--llm-preset`).
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Its name on the command line.
    pub name: &'static str,
    /// The API root.
    pub base_url: &'static str,
    /// The model name sent (local servers serve the one they loaded).
    pub model: &'static str,
    /// The variable an API key is read from (local servers need none).
    pub api_key_env: &'static str,
    /// The context assumed when the server does not report one.
    pub context: u32,
    /// Whether tokens cost money (local servers: no).
    pub priced: bool,
}

/// The presets: DeepSeek, and the common local servers.
pub const PRESETS: [Preset; 4] = [
    Preset {
        name: "deepseek",
        base_url: "https://api.deepseek.com",
        model: "deepseek-chat",
        api_key_env: "DEEPSEEK_API_KEY",
        context: 65_536,
        priced: true,
    },
    // llama.cpp's `llama-server` (and llama-cpp-python's server) on its default port.
    Preset {
        name: "llama-cpp",
        base_url: "http://127.0.0.1:8080/v1",
        model: "local",
        api_key_env: "LLAMA_API_KEY",
        context: 4096,
        priced: false,
    },
    // Ollama's OpenAI endpoint; its default context is small and it cuts
    // longer prompts silently, so the context is set to match OLLAMA_CONTEXT_LENGTH.
    Preset {
        name: "ollama",
        base_url: "http://127.0.0.1:11434/v1",
        model: "llama3.2",
        api_key_env: "OLLAMA_API_KEY",
        context: 4096,
        priced: false,
    },
    Preset {
        name: "vllm",
        base_url: "http://127.0.0.1:8000/v1",
        model: "local",
        api_key_env: "VLLM_API_KEY",
        context: 8192,
        priced: false,
    },
];

/// The context to assume for `base_url` when neither the settings nor the
/// server say: a preset's, else [`DEFAULT_CONTEXT`].
#[must_use]
pub fn fallback_context(base_url: &str) -> u32 {
    let url = base_url.trim_end_matches('/');
    PRESETS
        .iter()
        .find(|p| p.base_url == url)
        .map_or(DEFAULT_CONTEXT, |p| p.context)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_preset_gives_its_context_when_the_server_does_not() {
        assert_eq!(fallback_context("http://127.0.0.1:8080/v1/"), 4096);
        assert_eq!(fallback_context("https://api.deepseek.com"), 65_536);
        assert_eq!(fallback_context("http://gpu-box:9000/v1"), DEFAULT_CONTEXT);
    }
}
